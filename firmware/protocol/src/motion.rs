//! The thesis's random motion (§4.5, Figure 22, Appendix B `update_frame()`), shared by
//! the root, which moves the objects, and the PC, which reproduces every frame's object
//! positions for its ground truth.
//!
//! # The motion
//! Every frame, for every moving object in order and for each of its centre's x, y and
//! z in turn:
//!
//! ```text
//! random = rand()/RAND_MAX + random/RAND_MAX      (stored)
//! random = 2π · random                            (stored)
//! data   = sin(random)                            (stored)
//! centre = centre + SPEED · data                  (stored)
//! ```
//!
//! `random` is one value carried from axis to axis, object to object and frame to frame
//! (the thesis's global `float random`, started as `random = rand()` in the root's
//! `main()`), so its previous value leaks into the next angle by `1/RAND_MAX` — kept as
//! the thesis wrote it. `rand()` is the C library's generator as TI's runtime (and the
//! ANSI C standard's example) defines it: `next = next·1103515245 + 12345`, result
//! `(next / 65536) mod 32768`, `RAND_MAX = 32767`; `srand(seed)` sets `next = seed`.
//!
//! # Bit for bit
//! Every value the thesis keeps in a C variable is *stored*: rounded as storing the
//! scalar to C40 memory and loading it back rounds it ([`stored`]: exact for `f32` and
//! `f64`, the truncation to single precision for the C40's format). All arithmetic is
//! the firmware's [`Scalar`], and `sin` is [`c40::rts::sin`]. So the PC running
//! [`RandomMotion`] with the scalar type the firmware runs with gets exactly the
//! centres the root sends, frame after frame.
//!
//! # Which objects move
//! Only spheres move (the thesis: "right now, only good for spheres and other objects
//! with a definite center"). The root keeps the first [`MAX_MOVERS`] spheres of the
//! scene in id order; the random motion moves the first `n` of them (`n` from `START`,
//! 0 meaning all of them), in id order, every frame. The PC moves the same spheres in
//! the same order with [`RandomMotion::advance`].

use c40::{rts, Scalar};

/// `RAND_MAX` of the C library.
pub const RAND_MAX: u32 = 32767;

/// The most spheres the root keeps positions (and holders) for: the spheres that can
/// move. Spheres after the first `MAX_MOVERS` of a scene never move.
pub const MAX_MOVERS: u32 = 512;

/// `2π` as the firmware's constant (`(float) M_PI * 2.0`: doubling is exact).
const TWO_PI: f64 = core::f64::consts::TAU;

/// A scalar rounded as storing it to memory and loading it back rounds it.
#[inline]
pub fn stored<S: Scalar>(x: S) -> S {
    S::from_words(x.to_words())
}

/// The C library's `rand()` (`srand(seed)` is [`Rand::new`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rand {
    /// The generator's state (`next`).
    pub next: u32,
}

impl Rand {
    /// `srand(seed)`.
    pub const fn new(seed: u32) -> Rand {
        Rand { next: seed }
    }

    /// `rand()`: 0 ..= [`RAND_MAX`].
    pub fn rand(&mut self) -> u32 {
        self.next = self.next.wrapping_mul(1_103_515_245).wrapping_add(12_345);
        (self.next >> 16) & RAND_MAX
    }
}

/// The random motion's whole state: the generator and the carried `random` value, as
/// the words the root keeps in its memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MotionState {
    /// The generator's `next`.
    pub rand: u32,
    /// `random`, as [`Scalar::to_words`] writes it.
    pub random: [u32; 2],
}

/// The random motion of thesis §4.5 with scalar `S`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RandomMotion<S> {
    rand: Rand,
    random: S,
    speed: S,
}

impl<S: Scalar> RandomMotion<S> {
    /// The motion of a run with `seed` and `speed` (scene units per frame): `srand(seed)`
    /// then `random = rand()`, as the thesis's root `main()` starts.
    pub fn new(seed: u32, speed: S) -> RandomMotion<S> {
        let mut rand = Rand::new(seed);
        let first = rand.rand();
        RandomMotion {
            rand,
            random: stored(S::from_i32(first as i32)),
            speed: stored(speed),
        }
    }

    /// The motion continued from a saved state.
    pub fn from_state(state: MotionState, speed: S) -> RandomMotion<S> {
        RandomMotion {
            rand: Rand::new(state.rand),
            random: S::from_words(state.random),
            speed: stored(speed),
        }
    }

    /// The state to save.
    pub fn state(&self) -> MotionState {
        MotionState {
            rand: self.rand.next,
            random: self.random.to_words(),
        }
    }

    /// The next coordinate offset, `SPEED · sin(random)` (one axis of Figure 22).
    pub fn offset(&mut self) -> S {
        let rand_max = S::from_i32(RAND_MAX as i32);
        let r = S::from_i32(self.rand.rand() as i32);
        self.random = stored(r / rand_max + self.random / rand_max);
        self.random = stored(S::from_f64(TWO_PI) * self.random);
        let data = stored(rts::sin(self.random));
        self.speed * data
    }

    /// One object's new centre: x, y, z in turn, each stored.
    pub fn step(&mut self, center: [S; 3]) -> [S; 3] {
        let mut c = center;
        for v in c.iter_mut() {
            *v = stored(*v + self.offset());
        }
        c
    }

    /// One frame: every centre of `centers` (the moving spheres, in id order) moved.
    pub fn advance(&mut self, centers: &mut [[S; 3]]) {
        for c in centers.iter_mut() {
            *c = self.step(*c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use c40::F40;

    #[test]
    fn rand_is_the_ansi_c_generator() {
        // srand(1): the classic first values of the ANSI C sample generator.
        let mut r = Rand::new(1);
        let v: [u32; 5] = [r.rand(), r.rand(), r.rand(), r.rand(), r.rand()];
        assert_eq!(v, [16838, 5758, 10113, 17515, 31051]);
    }

    #[test]
    fn the_motion_resumes_from_its_saved_state_bit_for_bit() {
        let speed = F40::from_f64(1.0);
        let mut a = RandomMotion::<F40>::new(7, speed);
        let mut centers = [[F40::from_f64(1.0), F40::from_f64(-2.0), F40::from_f64(3.5)]; 4];
        a.advance(&mut centers);
        let saved = a.state();
        let mut b = RandomMotion::<F40>::from_state(saved, speed);
        let mut c1 = centers;
        let mut c2 = centers;
        a.advance(&mut c1);
        b.advance(&mut c2);
        for (p, q) in c1.iter().zip(c2.iter()) {
            for k in 0..3 {
                assert_eq!(p[k].to_words(), q[k].to_words());
            }
        }
    }

    #[test]
    fn each_axis_moves_by_at_most_the_speed() {
        let speed = 5.0f64;
        let mut m = RandomMotion::<f64>::new(0, speed);
        let mut c = [[0.0f64; 3]; 20];
        for _ in 0..10 {
            let before = c;
            m.advance(&mut c);
            for (p, q) in before.iter().zip(c.iter()) {
                for k in 0..3 {
                    assert!((q[k] - p[k]).abs() <= speed * (1.0 + 1e-8));
                }
            }
        }
        assert!(c.iter().any(|p| p[0].abs() > 1.0), "objects do move");
    }

    #[test]
    fn speed_zero_moves_nothing() {
        let mut m = RandomMotion::<F40>::new(3, F40::from_f64(0.0));
        let c0 = [F40::from_f64(1.25), F40::from_f64(2.5), F40::from_f64(-3.0)];
        let c1 = m.step(c0);
        for k in 0..3 {
            assert_eq!(c0[k].to_words(), c1[k].to_words());
        }
    }
}
