//! What each piece of C40 work costs, in H1 cycles of a 'C40-50 (40 ns).
//!
//! This is the one place where cycle counts live (architecture brief §2.2). Three kinds:
//!
//! * [`op`]: the arithmetic instructions, charged automatically by
//!   [`Metered`](crate::scalar::Metered) as the firmware computes.
//! * Memory accesses: one cycle plus the region's wait states, charged by the machine on
//!   every read and write ([`MemoryMap`](crate::memmap::MemoryMap) holds the wait
//!   states).
//! * [`Overhead`]: control flow that host-compiled firmware does not execute as C40
//!   instructions (calls, loops, branches, interrupt entry), charged explicitly by the
//!   firmware at natural points with [`Machine::charge`](crate::machine::Machine::charge).
//!
//! Every figure is justified in `docs/cost-model.md` by the C40 instruction sequence it
//! stands for. Instruction timing: one instruction per cycle without conflicts; a
//! standard branch, call or return costs 4 cycles (1 plus 3 pipeline-flush cycles);
//! facts §6.

/// Cycles of single arithmetic instructions and of the compiler runtime's sequences.
pub mod op {
    /// ADDF: extended-precision add (facts §6: one instruction per cycle).
    pub const ADDF: u32 = 1;
    /// SUBF.
    pub const SUBF: u32 = 1;
    /// MPYF: single-cycle 40-bit float multiply (thesis §2.1.1).
    pub const MPYF: u32 = 1;
    /// NEGF.
    pub const NEGF: u32 = 1;
    /// ABSF.
    pub const ABSF: u32 = 1;
    /// CMPF (the branch that consumes its flags is charged as control overhead).
    pub const CMPF: u32 = 1;
    /// FIX.
    pub const FIX: u32 = 1;
    /// FLOAT.
    pub const FLOAT: u32 = 1;
    /// RND.
    pub const RND: u32 = 1;
    /// Loading a floating-point constant (LDF from the constant pool, or a short
    /// immediate).
    pub const LOAD_CONSTANT: u32 = 1;

    /// Cycles of a standard CALL plus the matching RETS (4 + 4, facts §6).
    pub const CALL_RETURN: u32 = 8;

    /// Newton–Raphson steps the compiler runtime uses for division and square root
    /// (GCC's C4x `___divqf3`: "16 bits accuracy" after one step, "32 bits accuracy"
    /// after the second; facts §5.4).
    pub const RUNTIME_NR_STEPS: u32 = 2;

    /// Cycles of a reciprocal with `steps` Newton–Raphson steps:
    /// `RCPF` (1), then per step `MPYF` b·x, `SUBRF` 2.0, `MPYF` x (3), then `RND` (1).
    /// The sequence is written out on [`F40::recip_nr`](crate::F40::recip_nr); a test in
    /// `float::nr` counts the instructions it executes against this function.
    pub const fn recip_cycles(steps: u32) -> u32 {
        1 + 3 * steps + 1
    }
    /// Cycles of a division `a / b` with `steps` steps: the reciprocal sequence without
    /// its RND, one `MPYF` by `a`, `RND`, inside a CALL/RETS to the runtime routine.
    /// Written out on [`F40::div_nr`](crate::F40::div_nr) and checked by the same test.
    pub const fn div_cycles(steps: u32) -> u32 {
        1 + 3 * steps + 1 + 1 + CALL_RETURN
    }
    /// Cycles of a square root with `steps` steps: `RSQRF` (1), `MPYF` 0.5·v (1), per
    /// step `MPYF` x·x, `MPYF` ·(0.5v), `SUBRF` 1.5, `MPYF` x (4), then `MPYF` v·x (1) and
    /// `RND` (1), inside a CALL/RETS. Written out on
    /// [`F40::sqrt_nr`](crate::F40::sqrt_nr) and checked by the same test.
    pub const fn sqrt_cycles(steps: u32) -> u32 {
        1 + 1 + 4 * steps + 1 + 1 + CALL_RETURN
    }

    /// Division as the firmware's `/` performs it.
    pub const DIV: u32 = div_cycles(RUNTIME_NR_STEPS);
    /// Reciprocal as `Scalar::recip` performs it (inline, no call).
    pub const RECIP: u32 = recip_cycles(RUNTIME_NR_STEPS);
    /// Square root as `Scalar::sqrt` performs it.
    pub const SQRT: u32 = sqrt_cycles(RUNTIME_NR_STEPS);
}

/// Control overhead of compiled C on the C40, charged at natural points.
///
/// The firmware of the thesis was unoptimised compiled C (thesis §6.2.2: "the code
/// should be optimized"), so calls carry a full frame set-up and loops use standard
/// (non-delayed) branches. Each entry's instruction sequence is written out in
/// `docs/cost-model.md`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Overhead {
    /// A C function call and return with a frame: CALL, PUSH AR3, LDI SP,AR3,
    /// ADDI n,SP … SUBI n,SP, POP AR3, RETS.
    Call,
    /// One iteration of a counted C loop: increment, compare, standard conditional
    /// branch back.
    LoopIteration,
    /// A taken standard conditional branch (an `if` whose body is skipped, or a
    /// `while` that exits).
    Branch,
    /// Integer bookkeeping of a few instructions (an index computation, a pointer
    /// increment, a field address): 3 single-cycle integer instructions.
    Bookkeeping,
    /// Taking an interrupt: the pipeline flush and vector fetch, plus the C interrupt
    /// routine's context save and restore, and RETI.
    InterruptService,
    /// Ray tracer: one pixel of the block loop (`Raytrace()`, thesis Appendix B):
    /// the `Trace_a_ray` arguments, `Write_pixel`, `grey_scale`, the buffer store, the
    /// loop.
    RtPixel,
    /// Ray tracer: one `Trace()` call below the depth limit (MTV `trace.c`), apart
    /// from the search and the shading.
    RtTrace,
    /// Ray tracer: one search of the hierarchies (MTV `Intersect`), fixed part:
    /// `num`/`den` set-up, queue reset, final empty test.
    RtIntersect,
    /// Ray tracer: one `CheckAndEnqueue` call and set-up (MTV `intersec.c`).
    RtSlabTest,
    /// Ray tracer: one slab of `CheckAndEnqueue`'s loop (swap, clip and reject
    /// tests).
    RtSlabAxis,
    /// Ray tracer: one `PriorityQueueInsert` (MTV `pqueue.c`) without its sift
    /// steps.
    RtPqInsert,
    /// Ray tracer: one sift step of the heap (a swap and the next loop test).
    RtPqSift,
    /// Ray tracer: one pop of `Intersect`'s loop: `PriorityQueueEmpty`,
    /// `PriorityQueueDelete` without sift steps, the distance cut, the kind test.
    RtPqDelete,
    /// Ray tracer: a composite taken from the queue (its child loop's set-up).
    RtBvVisit,
    /// Ray tracer: one primitive intersection called through the object's
    /// procedure table.
    RtPrimTest,
    /// Ray tracer: a primitive hit that becomes the nearest so far.
    RtHitUpdate,
    /// Ray tracer: one edge of the polygon crossing-number test.
    RtPolygonEdge,
    /// Ray tracer: a ray that hit: hit point, normal call, flip, and `Shade()`'s
    /// fixed part (MTV `shade.c`).
    RtShade,
    /// Ray tracer: one light of `Shade`'s loop (vector to the light, facing
    /// tests).
    RtLight,
    /// Ray tracer: a shadow ray's set-up and shadow-cache lookup.
    RtShadowRay,
    /// Ray tracer: `Shadow()` when the cache did not answer (calls, result,
    /// cache update).
    RtShadowSearch,
    /// Ray tracer: an unblocked light: diffuse bookkeeping and the highlight tests.
    RtLit,
    /// Ray tracer: the Phong highlight's `pow` call and its three adds.
    RtHighlight,
    /// Ray tracer: a reflected or transmitted ray spawned by `Shade`.
    RtSecondary,
    /// Ray tracer: building one object record (MTV `MakeSphere` and friends).
    RtMakeObject,
    /// Ray tracer: one `SortAndSplit` call (MTV `bound.c`) with `FindAxis`'s fixed
    /// part and the sort's set-up.
    RtSplit,
    /// Ray tracer: one object of `FindAxis`'s loop (with MTV's compare-min,
    /// store-max quirk).
    RtFindAxisObject,
    /// Ray tracer: one comparison of the build's sort (`compslabs` through a
    /// pointer).
    RtSortCompare,
    /// Ray tracer: one entry moved by the build's sort.
    RtSortMove,
    /// Ray tracer: a new composite of at most `BUNCHINGFACTOR` entries.
    RtBuildComposite,
    /// Ray tracer: one child of a new composite (copy and extents union).
    RtBuildChild,
}

impl Overhead {
    /// Every entry, for documentation and tests.
    pub const ALL: [Overhead; 31] = [
        Overhead::Call,
        Overhead::LoopIteration,
        Overhead::Branch,
        Overhead::Bookkeeping,
        Overhead::InterruptService,
        Overhead::RtPixel,
        Overhead::RtTrace,
        Overhead::RtIntersect,
        Overhead::RtSlabTest,
        Overhead::RtSlabAxis,
        Overhead::RtPqInsert,
        Overhead::RtPqSift,
        Overhead::RtPqDelete,
        Overhead::RtBvVisit,
        Overhead::RtPrimTest,
        Overhead::RtHitUpdate,
        Overhead::RtPolygonEdge,
        Overhead::RtShade,
        Overhead::RtLight,
        Overhead::RtShadowRay,
        Overhead::RtShadowSearch,
        Overhead::RtLit,
        Overhead::RtHighlight,
        Overhead::RtSecondary,
        Overhead::RtMakeObject,
        Overhead::RtSplit,
        Overhead::RtFindAxisObject,
        Overhead::RtSortCompare,
        Overhead::RtSortMove,
        Overhead::RtBuildComposite,
        Overhead::RtBuildChild,
    ];

    /// The entry's cost in H1 cycles.
    pub const fn cycles(self) -> u32 {
        match self {
            // CALL 4 + PUSH 1 + LDI 1 + ADDI 1 + SUBI 1 + POP 1 + RETS 4.
            Overhead::Call => 13,
            // ADDI 1 + CMPI 1 + Bcond 4.
            Overhead::LoopIteration => 6,
            // CMPI/TSTB is charged with the data it tests; the taken branch costs 4.
            Overhead::Branch => 4,
            Overhead::Bookkeeping => 3,
            // Latency 4 (flush, vector fetch) + PUSH ST + 9 PUSH/PUSHF of the registers
            // a C routine may use (R0–R3 integer and float halves, AR0–AR2, DP, IR0) + the
            // matching POPs + RETI 4: see docs/cost-model.md.
            Overhead::InterruptService => 4 + 1 + 18 + 18 + 1 + 4,
            // The ray tracer's entries (firmware/raytrace): each is the sum of the
            // sequence written out in docs/cost-model.md, "Ray tracer".
            Overhead::RtPixel => 111,
            Overhead::RtTrace => 43,
            Overhead::RtIntersect => 83,
            Overhead::RtSlabTest => 23,
            Overhead::RtSlabAxis => 32,
            Overhead::RtPqInsert => 61,
            Overhead::RtPqSift => 29,
            Overhead::RtPqDelete => 79,
            Overhead::RtBvVisit => 9,
            Overhead::RtPrimTest => 28,
            Overhead::RtHitUpdate => 18,
            Overhead::RtPolygonEdge => 23,
            Overhead::RtShade => 106,
            Overhead::RtLight => 36,
            Overhead::RtShadowRay => 22,
            Overhead::RtShadowSearch => 42,
            Overhead::RtLit => 14,
            Overhead::RtHighlight => 21,
            Overhead::RtSecondary => 46,
            Overhead::RtMakeObject => 48,
            Overhead::RtSplit => 140,
            Overhead::RtFindAxisObject => 63,
            Overhead::RtSortCompare => 48,
            Overhead::RtSortMove => 8,
            Overhead::RtBuildComposite => 57,
            Overhead::RtBuildChild => 65,
        }
    }

    /// A short name for reports.
    pub const fn name(self) -> &'static str {
        match self {
            Overhead::Call => "call",
            Overhead::LoopIteration => "loop iteration",
            Overhead::Branch => "branch",
            Overhead::Bookkeeping => "bookkeeping",
            Overhead::InterruptService => "interrupt service",
            Overhead::RtPixel => "rt pixel",
            Overhead::RtTrace => "rt trace",
            Overhead::RtIntersect => "rt intersect",
            Overhead::RtSlabTest => "rt slab test",
            Overhead::RtSlabAxis => "rt slab axis",
            Overhead::RtPqInsert => "rt pq insert",
            Overhead::RtPqSift => "rt pq sift",
            Overhead::RtPqDelete => "rt pq delete",
            Overhead::RtBvVisit => "rt bv visit",
            Overhead::RtPrimTest => "rt prim test",
            Overhead::RtHitUpdate => "rt hit update",
            Overhead::RtPolygonEdge => "rt polygon edge",
            Overhead::RtShade => "rt shade",
            Overhead::RtLight => "rt light",
            Overhead::RtShadowRay => "rt shadow ray",
            Overhead::RtShadowSearch => "rt shadow search",
            Overhead::RtLit => "rt lit",
            Overhead::RtHighlight => "rt highlight",
            Overhead::RtSecondary => "rt secondary",
            Overhead::RtMakeObject => "rt make object",
            Overhead::RtSplit => "rt split",
            Overhead::RtFindAxisObject => "rt find axis object",
            Overhead::RtSortCompare => "rt sort compare",
            Overhead::RtSortMove => "rt sort move",
            Overhead::RtBuildComposite => "rt build composite",
            Overhead::RtBuildChild => "rt build child",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runtime_sequences_have_the_documented_lengths() {
        assert_eq!(op::DIV, 17);
        assert_eq!(op::RECIP, 8);
        assert_eq!(op::SQRT, 20);
        assert_eq!(op::div_cycles(1), 14);
        assert_eq!(op::sqrt_cycles(3), 24);
    }

    #[test]
    fn every_overhead_entry_costs_something() {
        for o in Overhead::ALL {
            assert!(o.cycles() > 0, "{}", o.name());
        }
    }
}
