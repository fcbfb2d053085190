//! The SIMD driver's lane groups on x86-64: one AVX register of 8 lanes
//! ([`Avx8`]) or one AVX-512 register of 16 ([`Avx16`]), each operation one
//! instruction. Written with intrinsics rather than left to LLVM's
//! vectoriser: on `[f32; W]` loops it kept re-packing values through
//! memory (partial stores, then full-width loads), which cost more than the
//! arithmetic; here every value stays a register.
//!
//! IEEE operations, and a fused multiply-add only where the scalar `f32`
//! solver fuses (`f32::mul_add`, fast mode), so every lane rounds as it
//! does; `rsqrt_estimate` is `rsqrtps` on 8 lanes at a
//! time, the instruction [`rsqrt_estimate4`] issues on 4 (AVX-512's own
//! `rsqrt14` gives other bits).
//!
//! # Soundness
//! Every method runs AVX and FMA (or AVX-512F) instructions. Values of
//! these types are only made inside `simd_blocks` instantiated for them,
//! which only `simd_blocks_avx2` / `simd_blocks_avx512` call, each `unsafe`
//! and called only once the CPU was found to support AVX2 and FMA / AVX-512F
//! ([`super::SimdBuild::supported`]). That is the safety argument of every
//! `unsafe` block below.

#[cfg(doc)]
use super::lanes::rsqrt_estimate4;
use super::lanes::{whole_part, Group, Lane};
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Sub};

/// Eight lanes in one AVX register.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(super) struct Avx8(__m256);

/// Sixteen lanes in one AVX-512 register.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(super) struct Avx16(__m512);

/// `+ − × ÷` of `$ty` as the intrinsics `$add`, `$sub`, `$mul`, `$div`.
macro_rules! arithmetic {
    ($ty:ident: $($tr:ident $f:ident $i:ident),*) => {
        $(impl $tr for $ty {
            type Output = $ty;
            #[inline(always)]
            fn $f(self, o: $ty) -> $ty {
                // SAFETY: see the module's soundness note.
                $ty(unsafe { $i(self.0, o.0) })
            }
        })*
    };
}
arithmetic!(Avx8: Add add _mm256_add_ps, Sub sub _mm256_sub_ps, Mul mul _mm256_mul_ps, Div div _mm256_div_ps);
arithmetic!(Avx16: Add add _mm512_add_ps, Sub sub _mm512_sub_ps, Mul mul _mm512_mul_ps, Div div _mm512_div_ps);

/// [`Group`] for `$ty`, a `repr(transparent)` vector of `$w` `f32`, with
/// the methods `$more` of its own.
macro_rules! group {
    ($ty:ident, $w:literal, { $($more:tt)* }) => {
        impl Group for $ty {
            const WIDTH: usize = $w;
            #[inline(always)]
            fn lanes(&self) -> &[f32] {
                // SAFETY: the vector is `$w` f32 in place (same size, no
                // stricter alignment for the array), every bit pattern
                // valid either way.
                unsafe { &*(self as *const Self).cast::<[f32; $w]>() }
            }
            #[inline(always)]
            fn lanes_mut(&mut self) -> &mut [f32] {
                // SAFETY: as in `lanes`.
                unsafe { &mut *(self as *mut Self).cast::<[f32; $w]>() }
            }
            $($more)*
        }
    };
}
group!(Avx8, 8, {
    #[inline(always)]
    fn bits(m: __m256) -> u64 {
        // SAFETY: AVX (the module's soundness note).
        u64::from(unsafe { _mm256_movemask_ps(m) } as u32)
    }
    /// Two 4 × 4 transpositions side by side (row `l` and `l + 4` share a
    /// register): eight 16-byte loads and eight shuffles.
    #[inline(always)]
    fn rows_to_lanes(row: impl Fn(usize) -> [f32; 4]) -> [Self; 4] {
        let rows: [[f32; 4]; 8] = std::array::from_fn(row);
        // SAFETY: AVX (the module's soundness note); each load reads the
        // 16 bytes of one of `rows`' arrays.
        unsafe {
            let a0 = _mm256_loadu2_m128(rows[4].as_ptr(), rows[0].as_ptr());
            let a1 = _mm256_loadu2_m128(rows[5].as_ptr(), rows[1].as_ptr());
            let a2 = _mm256_loadu2_m128(rows[6].as_ptr(), rows[2].as_ptr());
            let a3 = _mm256_loadu2_m128(rows[7].as_ptr(), rows[3].as_ptr());
            let (t0, t1) = (_mm256_unpacklo_ps(a0, a1), _mm256_unpackhi_ps(a0, a1));
            let (t2, t3) = (_mm256_unpacklo_ps(a2, a3), _mm256_unpackhi_ps(a2, a3));
            [
                Avx8(_mm256_shuffle_ps::<0x44>(t0, t2)),
                Avx8(_mm256_shuffle_ps::<0xee>(t0, t2)),
                Avx8(_mm256_shuffle_ps::<0x44>(t1, t3)),
                Avx8(_mm256_shuffle_ps::<0xee>(t1, t3)),
            ]
        }
    }
    /// The inverse transposition, then one 16-byte row per lane.
    #[inline(always)]
    fn lanes_to_rows(regs: [Self; 4], mut put: impl FnMut(usize, [f32; 4])) {
        let [Avx8(x), Avx8(y), Avx8(z), Avx8(w)] = regs;
        // SAFETY: AVX (the module's soundness note); `__m128` and
        // `[f32; 4]` are the same 16 bytes, any bit pattern valid.
        unsafe {
            let (t0, t1) = (_mm256_unpacklo_ps(x, y), _mm256_unpackhi_ps(x, y));
            let (t2, t3) = (_mm256_unpacklo_ps(z, w), _mm256_unpackhi_ps(z, w));
            let pairs = [
                _mm256_shuffle_ps::<0x44>(t0, t2),
                _mm256_shuffle_ps::<0xee>(t0, t2),
                _mm256_shuffle_ps::<0x44>(t1, t3),
                _mm256_shuffle_ps::<0xee>(t1, t3),
            ];
            for (l, r) in pairs.into_iter().enumerate() {
                put(
                    l,
                    std::mem::transmute::<__m128, [f32; 4]>(_mm256_castps256_ps128(r)),
                );
                put(
                    l + 4,
                    std::mem::transmute::<__m128, [f32; 4]>(_mm256_extractf128_ps::<1>(r)),
                );
            }
        }
    }
});
group!(Avx16, 16, {
    #[inline(always)]
    fn bits(m: __mmask16) -> u64 {
        u64::from(m)
    }
});

// SAFETY (every block in both impls): see the module's soundness note.
impl Lane for Avx8 {
    whole_part!();
    type Mask = __m256;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Avx8(unsafe { _mm256_set1_ps(v) })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Avx8(unsafe { _mm256_sqrt_ps(self.0) })
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        Avx8(unsafe { _mm256_fmadd_ps(self.0, b.0, c.0) })
    }
    #[inline(always)]
    fn rsqrt_estimate(self) -> Self {
        Avx8(unsafe { _mm256_rsqrt_ps(self.0) })
    }
    #[inline(always)]
    fn le(self, o: Self) -> __m256 {
        unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn gt(self, o: Self) -> __m256 {
        unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn select(m: __m256, a: Self, b: Self) -> Self {
        Avx8(unsafe { _mm256_blendv_ps(b.0, a.0, m) })
    }
    #[inline(always)]
    fn and(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_and_ps(a, b) }
    }
    #[inline(always)]
    fn or(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_or_ps(a, b) }
    }
    #[inline(always)]
    fn not(a: __m256) -> __m256 {
        unsafe { _mm256_xor_ps(a, _mm256_castsi256_ps(_mm256_set1_epi32(-1))) }
    }
    #[inline(always)]
    fn any(a: __m256) -> bool {
        unsafe { _mm256_movemask_ps(a) != 0 }
    }
    #[inline(always)]
    fn all(a: __m256) -> bool {
        unsafe { _mm256_movemask_ps(a) == 0xff }
    }
}

impl Lane for Avx16 {
    whole_part!();
    type Mask = __mmask16;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Avx16(unsafe { _mm512_set1_ps(v) })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Avx16(unsafe { _mm512_sqrt_ps(self.0) })
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        Avx16(unsafe { _mm512_fmadd_ps(self.0, b.0, c.0) })
    }
    #[inline(always)]
    fn rsqrt_estimate(self) -> Self {
        // Two 8-lane `rsqrtps`, joined again.
        unsafe {
            let halves = _mm512_castps_pd(self.0);
            let lo = _mm256_rsqrt_ps(_mm512_castps512_ps256(self.0));
            let hi = _mm256_rsqrt_ps(_mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(halves)));
            let joined = _mm512_insertf64x4::<1>(
                _mm512_castpd256_pd512(_mm256_castps_pd(lo)),
                _mm256_castps_pd(hi),
            );
            Avx16(_mm512_castpd_ps(joined))
        }
    }
    #[inline(always)]
    fn le(self, o: Self) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn gt(self, o: Self) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn select(m: __mmask16, a: Self, b: Self) -> Self {
        Avx16(unsafe { _mm512_mask_blend_ps(m, b.0, a.0) })
    }
    #[inline(always)]
    fn and(a: __mmask16, b: __mmask16) -> __mmask16 {
        a & b
    }
    #[inline(always)]
    fn or(a: __mmask16, b: __mmask16) -> __mmask16 {
        a | b
    }
    #[inline(always)]
    fn not(a: __mmask16) -> __mmask16 {
        !a
    }
    #[inline(always)]
    fn any(a: __mmask16) -> bool {
        a != 0
    }
    #[inline(always)]
    fn all(a: __mmask16) -> bool {
        a == 0xffff
    }
}
