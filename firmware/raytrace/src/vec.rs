//! Three-component vectors over a [`Scalar`], and the ray.
//!
//! Every operation is written out in the order the reference renderer's `glam` code
//! evaluates it (`a·b = (ax·bx + ay·by) + az·bz`, the cross product component by
//! component, `normalize(v) = v · (1/|v|)`), so that with `f64` the firmware computes the
//! same bits as `host/src/reference` wherever the two follow the same formula of
//! `docs/ray-tracer.md`. Every operation goes through the scalar type, so a
//! [`Metered`](c40::Metered) scalar charges each ADDF, MPYF and division.

use c40::memmap::Addr;
use c40::{Machine, Scalar};
use core::ops::{Add, Div, Mul, Neg, Sub};

/// A vector (or point, or colour) of three scalars.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vec3<S> {
    /// x (or red).
    pub x: S,
    /// y (or green).
    pub y: S,
    /// z (or blue).
    pub z: S,
}

impl<S: Scalar> Vec3<S> {
    /// A vector from its components.
    #[inline]
    pub const fn new(x: S, y: S, z: S) -> Self {
        Vec3 { x, y, z }
    }

    /// A vector of constants (three constant loads on the C40).
    #[inline]
    pub fn from_f64(x: f64, y: f64, z: f64) -> Self {
        Vec3::new(S::from_f64(x), S::from_f64(y), S::from_f64(z))
    }

    /// The zero vector.
    #[inline]
    pub fn zero() -> Self {
        let z = S::zero();
        Vec3::new(z, z, z)
    }

    /// All three components equal to `s`.
    #[inline]
    pub fn splat(s: S) -> Self {
        Vec3::new(s, s, s)
    }

    /// Component `axis` (0 = x, 1 = y, anything else = z).
    #[inline]
    pub fn axis(self, axis: usize) -> S {
        match axis {
            0 => self.x,
            1 => self.y,
            _ => self.z,
        }
    }

    /// Dot product `(x·x' + y·y') + z·z'`.
    #[inline]
    pub fn dot(self, o: Self) -> S {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Cross product.
    #[inline]
    pub fn cross(self, o: Self) -> Self {
        Vec3::new(
            self.y * o.z - o.y * self.z,
            self.z * o.x - o.z * self.x,
            self.x * o.y - o.x * self.y,
        )
    }

    /// Each component times `s`.
    #[inline]
    pub fn scale(self, s: S) -> Self {
        Vec3::new(self.x * s, self.y * s, self.z * s)
    }

    /// Euclidean length.
    #[inline]
    pub fn length(self) -> S {
        self.dot(self).sqrt()
    }

    /// `self · (1/|self|)`. The caller makes sure the length is not zero.
    #[inline]
    pub fn normalize(self) -> Self {
        let rcp = S::one() / self.length();
        self.scale(rcp)
    }

    /// [`Vec3::normalize`], or `fallback` when the length is zero or its reciprocal
    /// overflows (glam's `normalize_or`).
    #[inline]
    pub fn normalize_or(self, fallback: Self) -> Self {
        let len = self.length();
        if !(len > S::zero()) {
            return fallback;
        }
        let rcp = S::one() / len;
        if !(rcp > S::zero() && rcp < S::from_f64(f64::MAX)) {
            return fallback;
        }
        self.scale(rcp)
    }

    /// Component-wise absolute value.
    #[inline]
    pub fn abs(self) -> Self {
        Vec3::new(self.x.abs(), self.y.abs(), self.z.abs())
    }

    /// Loads a vector stored at `addr` (three scalars of [`Scalar::WORDS`] words).
    #[inline]
    pub fn load<M: Machine>(m: &mut M, addr: Addr) -> Self {
        let w = S::WORDS as u32;
        Vec3::new(
            m.load(addr),
            m.load(addr.wrapping_add(w)),
            m.load(addr.wrapping_add(2 * w)),
        )
    }

    /// Stores the vector at `addr`.
    #[inline]
    pub fn store<M: Machine>(self, m: &mut M, addr: Addr) {
        let w = S::WORDS as u32;
        m.store(addr, self.x);
        m.store(addr.wrapping_add(w), self.y);
        m.store(addr.wrapping_add(2 * w), self.z);
    }
}

impl<S: Scalar> Add for Vec3<S> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Vec3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<S: Scalar> Sub for Vec3<S> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Vec3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl<S: Scalar> Neg for Vec3<S> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Vec3::new(-self.x, -self.y, -self.z)
    }
}

impl<S: Scalar> Mul<S> for Vec3<S> {
    type Output = Self;
    #[inline]
    fn mul(self, s: S) -> Self {
        self.scale(s)
    }
}

impl<S: Scalar> Div<S> for Vec3<S> {
    type Output = Self;
    /// Each component divided by `s`: three runtime divisions, as the reference's
    /// `v / s`.
    #[inline]
    fn div(self, s: S) -> Self {
        Vec3::new(self.x / s, self.y / s, self.z / s)
    }
}

/// A ray: origin and direction. Eye and light directions are unit length; reflected
/// and refracted directions are as `docs/ray-tracer.md` computes them (not
/// renormalised, as the reference renderer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray<S> {
    /// Origin.
    pub origin: Vec3<S>,
    /// Direction.
    pub dir: Vec3<S>,
}

impl<S: Scalar> Ray<S> {
    /// The point `origin + t·dir`, computed as the reference does (`o + t·d`).
    #[inline]
    pub fn at(&self, t: S) -> Vec3<S> {
        Vec3::new(
            self.origin.x + t * self.dir.x,
            self.origin.y + t * self.dir.y,
            self.origin.z + t * self.dir.z,
        )
    }
}

/// `x == 0` by CMPF (the C40's `==` on register bits would tell two encodings of zero
/// apart; a comparison does not). NaN is not zero.
#[inline]
pub(crate) fn is_zero<S: Scalar>(x: S) -> bool {
    x.partial_cmp(&S::zero()) == Some(core::cmp::Ordering::Equal)
}

/// `a == b` by CMPF.
#[inline]
pub(crate) fn same<S: Scalar>(a: S, b: S) -> bool {
    a.partial_cmp(&b) == Some(core::cmp::Ordering::Equal)
}
