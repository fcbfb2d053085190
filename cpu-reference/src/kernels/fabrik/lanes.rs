//! Lane types of the FABRIK solver: `f32` (one item), and for the SIMD
//! driver, register groups of lanes across chains ([`Lanes`] everywhere,
//! [`super::x86`]'s AVX2 and AVX-512 registers on x86-64), put side by
//! side in a [`Block`] of [`GROUPS`] groups ([`PLAIN_GROUPS`] for a plain
//! chain in AVX2).

use std::ops::{Add, Div, Mul, Sub};

/// Register groups per block: a chain's passes are one long dependency
/// chain of square roots and divisions, so one group leaves the divider
/// waiting on latency; four independent groups keep it busy (measured in
/// the probe and here: one group runs at about half the speed).
pub(super) const GROUPS: usize = 4;

/// Register groups per block of a plain chain in the AVX2 build: its step
/// (a subtraction, a length, a scale, a step per coordinate) keeps few
/// values live, so eight groups fit without spilling and hide the
/// ~45-cycle step latency that four leave exposed (B = 100 000, AVX2 +
/// rayon, one sitting: J = 4 2.51 → 2.22 ms, J = 16 13.9 → 12.4 ms, fast
/// mode alike). Its passes skip the groups whose lanes all stopped, so a
/// larger block does not wait longer for its slowest lane. A limited or
/// tree step holds frames and sums: eight groups spilled there (J = 4 with
/// limits 13.4 → 18.1 ms), so those shapes keep [`GROUPS`].
/// 64 lanes is also the most a block's `u64` lane mask holds, so the
/// 16-lane AVX-512 build keeps four.
pub(super) const PLAIN_GROUPS: usize = 8;

/// What the solver needs of a lane: IEEE arithmetic (a multiply-add is
/// fused in every lane type or in none, so every lane type rounds alike),
/// comparisons and selects.
pub(super) trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    type Mask: Copy;
    fn splat(v: f32) -> Self;
    fn sqrt(self) -> Self;
    /// `self × b + c`, rounded once (fast mode).
    fn mul_add(self, b: Self, c: Self) -> Self;
    /// The hardware estimate of `1 / sqrt(self)` (fast mode), lane by
    /// lane the same instruction for every lane type.
    fn rsqrt_estimate(self) -> Self;
    /// `self <= o` (false for NaN).
    fn le(self, o: Self) -> Self::Mask;
    /// `self > o` (false for NaN).
    fn gt(self, o: Self) -> Self::Mask;
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    fn not(a: Self::Mask) -> Self::Mask;
    fn any(a: Self::Mask) -> bool;
    fn all(a: Self::Mask) -> bool;
    /// A register group of the value: [`Multi`]'s `K` groups; any other
    /// lane type is one group, itself. The plain-chain passes work a group
    /// at a time (`chain_step`).
    type Part: Lane;
    /// How many parts the value has.
    const PARTS: usize = 1;
    /// Part `k < PARTS`.
    fn part(self, k: usize) -> Self::Part;
    /// Sets part `k < PARTS`.
    fn set_part(&mut self, k: usize, v: Self::Part);
    /// Bit `k` set where part `k` of `m` has a lane set.
    #[inline(always)]
    fn live_parts(m: Self::Mask) -> u64 {
        u64::from(Self::any(m))
    }
}

/// [`Lane::Part`] of a lane type that is one register group.
macro_rules! whole_part {
    () => {
        type Part = Self;
        #[inline(always)]
        fn part(self, _: usize) -> Self {
            self
        }
        #[inline(always)]
        fn set_part(&mut self, _: usize, v: Self) {
            *self = v;
        }
    };
}
pub(super) use whole_part;

impl Lane for f32 {
    whole_part!();
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        f32::mul_add(self, b, c)
    }
    #[inline(always)]
    fn rsqrt_estimate(self) -> Self {
        rsqrt_estimate4([self; 4])[0]
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn and(a: bool, b: bool) -> bool {
        a && b
    }
    #[inline(always)]
    fn or(a: bool, b: bool) -> bool {
        a || b
    }
    #[inline(always)]
    fn not(a: bool) -> bool {
        !a
    }
    #[inline(always)]
    fn any(a: bool) -> bool {
        a
    }
    #[inline(always)]
    fn all(a: bool) -> bool {
        a
    }
}

/// `W` `f32` lanes, element-wise loops for LLVM to vectorize: the baseline
/// build's lane group (SSE2 on x86-64), and every build off x86-64.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(super) struct Lanes<const W: usize>(pub(super) [f32; W]);

/// `+ − × ÷` part by part over the `$n` parts (`.0[i]`) of `$ty`.
macro_rules! elementwise_ops {
    ([$($gen:tt)*] $ty:ty, $n:ident) => {
        elementwise_ops!(@op [$($gen)*] $ty, $n, Add, add, +);
        elementwise_ops!(@op [$($gen)*] $ty, $n, Sub, sub, -);
        elementwise_ops!(@op [$($gen)*] $ty, $n, Mul, mul, *);
        elementwise_ops!(@op [$($gen)*] $ty, $n, Div, div, /);
    };
    (@op [$($gen:tt)*] $ty:ty, $n:ident, $tr:ident, $f:ident, $op:tt) => {
        impl<$($gen)*> $tr for $ty {
            type Output = $ty;
            #[inline(always)]
            fn $f(self, o: $ty) -> $ty {
                let mut r = self;
                for i in 0..$n {
                    r.0[i] = self.0[i] $op o.0[i];
                }
                r
            }
        }
    };
}
elementwise_ops!([const W: usize] Lanes<W>, W);

#[allow(
    clippy::needless_range_loop,
    reason = "one indexed loop over lanes compiles to one vector instruction"
)]
impl<const W: usize> Lane for Lanes<W> {
    whole_part!();
    type Mask = [u32; W];
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Lanes([v; W])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let mut r = self;
        for l in 0..W {
            r.0[l] = self.0[l].sqrt();
        }
        r
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        let mut r = self;
        for l in 0..W {
            r.0[l] = self.0[l].mul_add(b.0[l], c.0[l]);
        }
        r
    }
    #[inline(always)]
    fn rsqrt_estimate(self) -> Self {
        let mut r = self;
        for (o, i) in r.0.chunks_exact_mut(4).zip(self.0.chunks_exact(4)) {
            let e = rsqrt_estimate4([i[0], i[1], i[2], i[3]]);
            o.copy_from_slice(&e);
        }
        r
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self::Mask {
        let mut m = [0; W];
        for l in 0..W {
            m[l] = if self.0[l] <= o.0[l] { !0 } else { 0 };
        }
        m
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        let mut m = [0; W];
        for l in 0..W {
            m[l] = if self.0[l] > o.0[l] { !0 } else { 0 };
        }
        m
    }
    #[inline(always)]
    fn select(m: Self::Mask, a: Self, b: Self) -> Self {
        let mut r = a;
        for l in 0..W {
            r.0[l] = if m[l] != 0 { a.0[l] } else { b.0[l] };
        }
        r
    }
    #[inline(always)]
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        let mut m = a;
        for l in 0..W {
            m[l] = a[l] & b[l];
        }
        m
    }
    #[inline(always)]
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        let mut m = a;
        for l in 0..W {
            m[l] = a[l] | b[l];
        }
        m
    }
    #[inline(always)]
    fn not(a: Self::Mask) -> Self::Mask {
        let mut m = a;
        for l in 0..W {
            m[l] = !a[l];
        }
        m
    }
    #[inline(always)]
    fn any(a: Self::Mask) -> bool {
        a.iter().fold(0, |m, &x| m | x) != 0
    }
    #[inline(always)]
    fn all(a: Self::Mask) -> bool {
        a.iter().fold(!0, |m, &x| m & x) == !0
    }
}

/// `K` independent lane groups side by side: each operation is issued once
/// per group, so the groups' dependency chains (square root → division →
/// next joint) overlap in the pipeline. Built from one-register groups so
/// that every operation stays a register operation.
#[derive(Clone, Copy, Debug)]
pub(super) struct Multi<L, const K: usize>([L; K]);

elementwise_ops!([L: Lane, const K: usize] Multi<L, K>, K);

#[allow(
    clippy::needless_range_loop,
    reason = "one indexed loop over lanes compiles to one vector instruction"
)]
impl<L: Lane, const K: usize> Lane for Multi<L, K> {
    type Mask = [L::Mask; K];
    type Part = L;
    const PARTS: usize = K;
    #[inline(always)]
    fn part(self, k: usize) -> L {
        self.0[k]
    }
    #[inline(always)]
    fn set_part(&mut self, k: usize, v: L) {
        self.0[k] = v;
    }
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Multi([L::splat(v); K])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let mut r = self;
        for k in 0..K {
            r.0[k] = self.0[k].sqrt();
        }
        r
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        let mut r = self;
        for k in 0..K {
            r.0[k] = self.0[k].mul_add(b.0[k], c.0[k]);
        }
        r
    }
    #[inline(always)]
    fn rsqrt_estimate(self) -> Self {
        let mut r = self;
        for k in 0..K {
            r.0[k] = self.0[k].rsqrt_estimate();
        }
        r
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self::Mask {
        let mut m = [self.0[0].le(o.0[0]); K];
        for k in 1..K {
            m[k] = self.0[k].le(o.0[k]);
        }
        m
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        let mut m = [self.0[0].gt(o.0[0]); K];
        for k in 1..K {
            m[k] = self.0[k].gt(o.0[k]);
        }
        m
    }
    #[inline(always)]
    fn select(m: Self::Mask, a: Self, b: Self) -> Self {
        let mut r = a;
        for k in 0..K {
            r.0[k] = L::select(m[k], a.0[k], b.0[k]);
        }
        r
    }
    #[inline(always)]
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        let mut m = a;
        for k in 0..K {
            m[k] = L::and(a[k], b[k]);
        }
        m
    }
    #[inline(always)]
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        let mut m = a;
        for k in 0..K {
            m[k] = L::or(a[k], b[k]);
        }
        m
    }
    #[inline(always)]
    fn not(a: Self::Mask) -> Self::Mask {
        let mut m = a;
        for k in 0..K {
            m[k] = L::not(a[k]);
        }
        m
    }
    #[inline(always)]
    fn any(a: Self::Mask) -> bool {
        a.iter().any(|&m| L::any(m))
    }
    #[inline(always)]
    fn live_parts(a: Self::Mask) -> u64 {
        a.iter()
            .rev()
            .fold(0, |b, &m| b << 1 | u64::from(L::any(m)))
    }
    #[inline(always)]
    fn all(a: Self::Mask) -> bool {
        a.iter().all(|&m| L::all(m))
    }
}

/// Four lanes' `1 / sqrt` estimates: `rsqrtps` on x86-64 (SSE, always
/// there; about 12 bits), the exact value elsewhere.
#[inline(always)]
pub(super) fn rsqrt_estimate4(x: [f32; 4]) -> [f32; 4] {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__m128, _mm_rsqrt_ps};
        // SAFETY: `[f32; 4]` and `__m128` are both 16 plain bytes, every
        // bit pattern valid for each; SSE is part of the x86-64 baseline.
        unsafe {
            let v: __m128 = std::mem::transmute::<[f32; 4], __m128>(x);
            std::mem::transmute::<__m128, [f32; 4]>(_mm_rsqrt_ps(v))
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        x.map(|v| 1.0 / v.sqrt())
    }
}

/// One register of lanes, seen as `f32`s to load and store the block.
pub(super) trait Group: Lane {
    /// Lanes in the register.
    const WIDTH: usize;
    fn lanes(&self) -> &[f32];
    fn lanes_mut(&mut self) -> &mut [f32];
    /// Bit `l` set where lane `l` of `m` is set.
    fn bits(m: Self::Mask) -> u64;

    /// `WIDTH` rows of four floats turned into four registers: lane `l` of
    /// register `k` is `row(l)[k]`.
    #[inline(always)]
    fn rows_to_lanes(row: impl Fn(usize) -> [f32; 4]) -> [Self; 4] {
        let mut r = [Self::splat(0.0); 4];
        for l in 0..Self::WIDTH {
            let v = row(l);
            for (k, reg) in r.iter_mut().enumerate() {
                reg.lanes_mut()[l] = v[k];
            }
        }
        r
    }

    /// The other way: `put(l, row)` with lane `l` of the four registers.
    #[inline(always)]
    fn lanes_to_rows(regs: [Self; 4], mut put: impl FnMut(usize, [f32; 4])) {
        for l in 0..Self::WIDTH {
            put(l, regs.map(|r| r.lanes()[l]));
        }
    }
}

impl<const W: usize> Group for Lanes<W> {
    const WIDTH: usize = W;
    #[inline(always)]
    fn lanes(&self) -> &[f32] {
        &self.0
    }
    #[inline(always)]
    fn lanes_mut(&mut self) -> &mut [f32] {
        &mut self.0
    }
    #[inline(always)]
    fn bits(m: Self::Mask) -> u64 {
        m.iter().rev().fold(0, |b, &x| b << 1 | u64::from(x != 0))
    }
}

/// A block of `K × G::WIDTH` chains: `K` register groups side by side.
pub(super) type Block<G, const K: usize> = Multi<G, K>;

impl<G: Group, const K: usize> Block<G, K> {
    /// Chains in the block.
    pub(super) const LANES: usize = K * G::WIDTH;

    /// The block's register groups.
    #[inline(always)]
    pub(super) fn groups(&self) -> &[G; K] {
        &self.0
    }

    /// The block's register groups, to load.
    #[inline(always)]
    pub(super) fn groups_mut(&mut self) -> &mut [G; K] {
        &mut self.0
    }

    /// Bit `l` set where lane `l` of `m` is set.
    #[inline(always)]
    pub(super) fn bits(m: [G::Mask; K]) -> u64 {
        const { assert!(Self::LANES <= 64, "a block's lanes fit its u64 mask") };
        m.iter().rev().fold(0, |b, &g| b << G::WIDTH | G::bits(g))
    }
}
