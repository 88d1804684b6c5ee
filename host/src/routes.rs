//! Can a network's routes deadlock? The buffer-dependency check of the firmware's
//! routing (`docs/protocol.md`, "Routing and flow control").
//!
//! A forwarded message waits in a landing buffer of one link for a buffer of the next
//! link on its route, in its buffer class (`ppds_protocol::mailbox::next_class`: class
//! 0, and class 1 from the first time a route turns to a lower port). If these waits can
//! close a circle, a run can deadlock with every buffer of the circle full. The check
//! follows every route of the emulator's own route tables with the firmware's class rule
//! and looks for a cycle in the "waits for" graph of buffers. The PPDS, lines and the
//! generators' 2-D and 3-D grids pass; rings do not (shortest routes around a ring close
//! a circle in one class), and `ppds run` refuses them before rendering instead of
//! deadlocking in the middle of a frame.

use c40_sim::topology::Topology;
use ppds_protocol::mailbox::next_class;
use std::collections::{BTreeMap, BTreeSet};

/// A buffer: (the node that sends, the port it sends on, the class).
pub type Channel = (usize, u8, u32);

/// The "waits for" edges between buffers.
pub type Dependencies = BTreeMap<Channel, BTreeSet<Channel>>;

/// Follows every route of `t` with the firmware's class rule: the dependency edges, or
/// why a route cannot be followed (no route, a route that turns back twice and so needs
/// a third class, a route that loops).
pub fn dependencies(t: &Topology) -> Result<Dependencies, String> {
    let routes = t.routes();
    let n = t.node_count();
    let mut edges = Dependencies::new();
    for s in 0..n {
        for d in 0..n {
            if s == d {
                continue;
            }
            let mut at = s;
            let mut prev: Option<Channel> = None;
            let mut steps = 0;
            while at != d {
                let hop = routes.next_hop(at, d).ok_or_else(|| {
                    format!(
                        "topology {}: no route from node {s} to node {d} at node {at}",
                        t.name()
                    )
                })?;
                let port = hop.port.index() as u8;
                let class = match prev {
                    None => 0,
                    Some((_, p, c)) => next_class(c, p, port).ok_or_else(|| {
                        format!(
                            "topology {}: the route from node {s} to node {d} turns back twice \
                             (at node {at}), which needs a third buffer class",
                            t.name()
                        )
                    })?,
                };
                let ch = (at, port, class);
                if let Some(p) = prev {
                    edges.entry(p).or_default().insert(ch);
                }
                prev = Some(ch);
                at = hop.node;
                steps += 1;
                if steps > n {
                    return Err(format!(
                        "topology {}: the route from node {s} to node {d} loops",
                        t.name()
                    ));
                }
            }
        }
    }
    Ok(edges)
}

/// A cycle of the dependency graph (its buffers in order, the first repeated at the
/// end), if it has one. Deterministic: the search visits buffers in order.
pub fn cycle(edges: &Dependencies) -> Option<Vec<Channel>> {
    // Iterative depth-first search with colours: absent new, 1 on the stack, 2 done.
    let mut colour: BTreeMap<Channel, u8> = BTreeMap::new();
    let next_of = |c: Channel| -> Vec<Channel> {
        // Popped from the end: reversed, so successors are tried in ascending order.
        edges
            .get(&c)
            .map(|s| s.iter().rev().copied().collect())
            .unwrap_or_default()
    };
    for &start in edges.keys() {
        if colour.contains_key(&start) {
            continue;
        }
        let mut stack: Vec<(Channel, Vec<Channel>)> = vec![(start, next_of(start))];
        colour.insert(start, 1);
        while let Some((node, next)) = stack.last_mut() {
            let node = *node;
            match next.pop() {
                Some(v) => match colour.get(&v) {
                    Some(1) => {
                        let mut c: Vec<Channel> = stack.iter().map(|(n, _)| *n).collect();
                        let i = c.iter().position(|&x| x == v).unwrap_or(0);
                        c.drain(..i);
                        c.push(v);
                        return Some(c);
                    }
                    Some(_) => {}
                    None => {
                        colour.insert(v, 1);
                        stack.push((v, next_of(v)));
                    }
                },
                None => {
                    colour.insert(node, 2);
                    stack.pop();
                }
            }
        }
    }
    None
}

/// `Ok` when no route needs a third class and the buffers cannot wait in a circle;
/// otherwise what is wrong, naming the topology and the circle.
pub fn check(t: &Topology) -> Result<(), String> {
    let edges = dependencies(t)?;
    match cycle(&edges) {
        None => Ok(()),
        Some(c) => {
            let shown: Vec<String> = c
                .iter()
                .take(8)
                .map(|(n, p, k)| format!("node {n} port {p} class {k}"))
                .collect();
            Err(format!(
                "topology {}: its routes can deadlock: the landing buffers of a circle of \
                 links can wait for each other ({}{}); the firmware's routing is \
                 deadlock-free on the PPDS, lines and grids (docs/protocol.md, \"Routing \
                 and flow control\"), not on rings",
                t.name(),
                shown.join(" → "),
                if c.len() > 8 { " → …" } else { "" }
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use c40_sim::topology;

    #[test]
    fn the_ppds_passes_and_a_ring_is_refused_by_name() {
        // The generators' lines and grids: tests/tests/grid_render.rs.
        check(&topology::generate("ppds").unwrap()).unwrap();
        let ring = topology::generate("ring-8").unwrap();
        let e = check(&ring).unwrap_err();
        assert!(e.contains("ring-8") && e.contains("deadlock"), "{e}");
    }
}
