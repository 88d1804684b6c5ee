//! The page cache's slots (`ppds_raytrace::pager::Slots`, `docs/raytrace-firmware.md`,
//! "Virtual memory"): which page is evicted, that a page entered by the current search
//! never is, and that evicting a page resets the word linking to it, evicts the pages
//! reached through it and forgets shadow-cache blockers in them.

use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::testing::FlatMachine;
use c40::Machine;
use ppds_raytrace::pager::{slot, Slots};

const MEM: Addr = 0x1000;
/// Link words outside the cache (as the cache table's state words are).
const LINKS: Addr = MEM;
/// A shadow cache of four words.
const SHADOW: Addr = MEM + 0x20;
const BASE: Addr = MEM + 0x40;
const PAGE: u32 = 16;
const SIZE: u32 = slot::HEADER + PAGE;

fn machine() -> FlatMachine {
    FlatMachine::new(MEM, 0x400)
}

fn slots(n: u32) -> Slots {
    Slots {
        base: BASE,
        top: BASE,
        end: BASE + n * SIZE,
        size: SIZE,
    }
}

/// Claims a slot for a root page linked from `LINKS + k`, marking the link resident as
/// the node does.
fn claim_root(m: &mut FlatMachine, s: &mut Slots, clock: u32, k: u32) -> Option<Addr> {
    let got = s.claim(m, clock, LINKS + k, 0, (SHADOW, 4))?;
    m.write(LINKS + k, 2);
    Some(got)
}

#[test]
fn the_least_recently_entered_page_goes_and_never_one_the_search_is_in() {
    let mut m = machine();
    let mut s = slots(3);
    let a = claim_root(&mut m, &mut s, 1, 0).unwrap();
    let b = claim_root(&mut m, &mut s, 1, 1).unwrap();
    let c = claim_root(&mut m, &mut s, 1, 2).unwrap();
    assert_eq!(
        (a, b, c, s.top),
        (BASE, BASE + SIZE, BASE + 2 * SIZE, s.end)
    );
    // Entered by searches 5, 3 and 4: search 6 evicts b's page, the oldest.
    Slots::touch(&mut m, a + slot::HEADER, 5);
    Slots::touch(&mut m, b + slot::HEADER, 3);
    Slots::touch(&mut m, c + slot::HEADER, 4);
    assert_eq!(claim_root(&mut m, &mut s, 6, 3), Some(b));
    assert_eq!(m.read(LINKS + 1), 0, "the evicted page's link is reset");
    assert_eq!(
        (m.read(LINKS), m.read(LINKS + 2), m.read(LINKS + 3)),
        (2, 2, 2)
    );
    // Search 7 has entered every page: nothing can go.
    for p in [a, b, c] {
        Slots::touch(&mut m, p + slot::HEADER, 7);
    }
    let before = m.mem.clone();
    assert_eq!(s.claim(&mut m, 7, LINKS + 4, 0, (SHADOW, 4)), None);
    assert_eq!(m.mem, before, "a refused claim changes nothing");
    // Search 8 may evict any: the first of the equally old, and says it evicted one.
    assert_eq!(
        s.claim_counting(&mut m, 8, LINKS + 4, 0, (SHADOW, 4)),
        Some((a, 1))
    );
    // A free slot evicts nothing: free b's by evicting it directly, then claim.
    assert_eq!(s.evict(&mut m, b, (SHADOW, 4)), 1);
    assert_eq!(
        s.claim_counting(&mut m, 9, LINKS + 5, 0, (SHADOW, 4)),
        Some((b, 0))
    );
    assert!(m.count(Overhead::LoopIteration) > 0 && m.count(Overhead::Call) > 0);
}

#[test]
fn evicting_a_page_evicts_the_pages_reached_through_it_and_their_shadow_blockers() {
    let mut m = machine();
    let mut s = slots(4);
    let none = (SHADOW, 4);
    // Slot 0 holds a page whose stand-in is in slot 1's page (slots reused: a child
    // below its parent); slot 2's page hangs from slot 0's; slot 3 is another root.
    let s0 = s.claim(&mut m, 1, BASE + SIZE + slot::HEADER + 3, BASE + SIZE, none);
    let s1 = claim_root(&mut m, &mut s, 1, 0);
    let s2 = s.claim(&mut m, 1, BASE + slot::HEADER + 5, BASE, none);
    let s3 = claim_root(&mut m, &mut s, 1, 1);
    assert_eq!(
        (s0, s1, s2, s3),
        (
            Some(BASE),
            Some(BASE + SIZE),
            Some(BASE + 2 * SIZE),
            Some(BASE + 3 * SIZE)
        )
    );
    // Their stand-ins say resident.
    m.write(BASE + SIZE + slot::HEADER + 3, BASE + slot::HEADER);
    m.write(BASE + slot::HEADER + 5, BASE + 2 * SIZE + slot::HEADER);
    // The shadow cache: a blocker in slot 2's page, one in slot 3's, one outside.
    m.write(SHADOW, BASE + 2 * SIZE + slot::HEADER + 7);
    m.write(SHADOW + 1, BASE + 3 * SIZE + slot::HEADER);
    m.write(SHADOW + 2, MEM + 0x300);
    assert_eq!(s.evict(&mut m, BASE + SIZE, none), 3);
    for k in 0..3 {
        assert_eq!(
            m.read(BASE + k * SIZE + slot::STATE),
            slot::FREE,
            "slot {k}"
        );
    }
    assert_eq!(m.read(BASE + 3 * SIZE + slot::STATE), slot::USED);
    assert_eq!(m.read(LINKS), 0, "the root page's link is reset");
    assert_eq!(m.read(LINKS + 1), 2, "the other root stays");
    assert_eq!(
        [m.read(SHADOW), m.read(SHADOW + 1), m.read(SHADOW + 2)],
        [0, BASE + 3 * SIZE + slot::HEADER, MEM + 0x300]
    );
    // The freed slots are used before anything else is evicted.
    assert_eq!(claim_root(&mut m, &mut s, 2, 2), Some(BASE));
    assert_eq!(m.read(BASE + 3 * SIZE + slot::STATE), slot::USED);
    assert_eq!(s.containing(&mut m, BASE + 3 * SIZE + slot::HEADER + 1), s3);
    assert_eq!(
        s.containing(&mut m, BASE + 3 * SIZE),
        None,
        "a header is no page"
    );
}
