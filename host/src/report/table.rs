//! The report as text: a frame table, then messages, links, memory and totals.

use super::{ms, Period, Report};
use std::fmt::Write;

fn pct(part: f64, whole: f64) -> String {
    if whole > 0.0 {
        format!("{:.1}%", 100.0 * part / whole)
    } else {
        "-".to_string()
    }
}

fn frame_row(out: &mut String, label: &str, p: &Period) {
    let c = p.cycles as f64;
    let pixels: Vec<String> = p
        .nodes
        .iter()
        .filter(|n| n.role == "worker")
        .map(|n| n.pixels.to_string())
        .collect();
    let traced = p.pixels_received.map_or("-".to_string(), |n| n.to_string());
    let coh = p
        .coherence
        .map_or("-".to_string(), |c| format!("{:.1}%", 100.0 * c));
    let blocks = p.blocks_received.map_or("-".to_string(), |n| n.to_string());
    let _ = writeln!(
        out,
        "{label:>6} {:>11.3} {traced:>9} {coh:>6} {blocks:>6} {:>8} {:>7} {:>10.3} {:>11.3} {:>7} {:>10} {:>11.3}  {}",
        ms(p.cycles),
        pct(p.split.worker_compute, c),
        pct(p.split.worker_wait, c),
        ms(p.split.link_transfer),
        ms(p.printer_port.busy_cycles),
        pct(p.printer_port.busy_cycles as f64, c),
        p.printer_port.bytes,
        p.printer_port.bytes_over_rate_seconds * 1000.0,
        pixels.join("/"),
    );
}

/// Renders the table.
pub fn render(r: &Report) -> String {
    let mut out = String::new();
    let i = &r.run;
    let _ = writeln!(
        out,
        "ppds run: {} on {} ({} nodes, root {}, card on node {} port {}), {}x{} {}, {} arithmetic, quantum {}, seed {}",
        i.scene, i.topology, i.nodes, i.root, i.card.0, i.card.1, i.width, i.height, i.pixels, i.scalar, i.quantum, i.seed
    );
    if i.vm == "pages" {
        let _ = writeln!(
            out,
            "virtual memory: pages of at most {} words ({})",
            i.page_words.unwrap_or(0),
            i.vm_reason
        );
    }
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "{:>6} {:>11} {:>9} {:>6} {:>6} {:>8} {:>7} {:>10} {:>11} {:>7} {:>10} {:>11}  pixels per worker",
        "frame",
        "time ms",
        "traced",
        "coh",
        "blocks",
        "compute",
        "wait",
        "links ms",
        "printer ms",
        "printer",
        "bytes",
        "bytes/rate"
    );
    for f in &r.frames {
        frame_row(&mut out, &f.frame.map_or("?".into(), |n| n.to_string()), f);
    }
    if r.tail.cycles > 0 || r.tail.printer_port.bytes > 0 {
        frame_row(&mut out, "tail", &r.tail);
    }
    frame_row(&mut out, "total", &r.totals);
    let _ = writeln!(
        out,
        "  traced: pixels traced (re-traced) in the frame; coh: 1 − traced ÷ image (thesis §6.1); blocks: IMAGE messages (on a grid a forwarded block is several);\n  compute and wait: mean over workers, % of the frame; links ms: word transfer summed over links;\n  bytes/rate: printer-port bytes ÷ {} B/s in ms (frame 1 includes loading the scene)",
        i.printer_port_bytes_per_second
    );
    let _ = writeln!(
        out,
        "  animation: {}, motion {}{}{}{}",
        if i.coherence {
            "motion picture coherence"
        } else {
            "full re-render of every frame"
        },
        i.motion,
        match i.moving {
            Some(n) => format!(", {n} of {} spheres moving", i.movers),
            None => format!(", all {} spheres moving", i.movers),
        },
        i.net_threshold
            .map_or(String::new(), |t| format!(", net threshold {t}")),
        if i.local_first {
            ", local-first search"
        } else {
            ""
        }
    );
    if r.frames.iter().any(|f| f.check.is_some()) {
        let _ = writeln!(
            out,
            "\nagainst the full re-render of the same motion\n{:>6} {:>11} {:>11} {:>9} {:>10} {:>5} {:>9}",
            "frame", "coh ms", "full ms", "speed-up", "differing", "max", "PSNR dB"
        );
        for f in &r.frames {
            let Some(c) = &f.check else { continue };
            let _ = writeln!(
                out,
                "{:>6} {:>11.3} {:>11.3} {:>9} {:>10} {:>5} {:>9}",
                f.frame.unwrap_or(0),
                f.seconds * 1000.0,
                c.full_seconds * 1000.0,
                c.speedup.map_or("-".into(), |x| format!("{x:.2}×")),
                c.differing,
                c.max_diff,
                c.psnr_db.map_or("identical".into(), |p| format!("{p:.2}"))
            );
        }
        if let Some(s) = &r.check {
            let _ = writeln!(
                out,
                "frames 2..: {:.3} s with coherence, {:.3} s in full, speed-up {}; at most {} pixels differ in a frame, lowest PSNR {}",
                s.coherence_seconds,
                s.full_seconds,
                s.speedup.map_or("-".into(), |x| format!("{x:.2}×")),
                s.max_differing,
                s.min_psnr_db.map_or("- (identical)".into(), |p| format!("{p:.2} dB"))
            );
        }
    }

    let _ = writeln!(
        out,
        "\nmessages (whole run)\n{:>12} {:>10} {:>12}",
        "type", "messages", "words"
    );
    for m in &r.totals.messages {
        let _ = writeln!(out, "{:>12} {:>10} {:>12}", m.kind, m.messages, m.words);
    }

    let _ = writeln!(
        out,
        "\nlinks (whole run)\n{:>4} {:>16} {:>16} {:>10} {:>10} {:>10} {:>9}",
        "link", "end A", "end B", "words A→B", "words B→A", "busy ms", "handovers"
    );
    for l in &r.totals.links {
        if l.words_a_to_b + l.words_b_to_a + l.handovers == 0 {
            continue;
        }
        let _ = writeln!(
            out,
            "{:>4} {:>16} {:>16} {:>10} {:>10} {:>10.3} {:>9}",
            l.link,
            l.ends[0],
            l.ends[1],
            l.words_a_to_b,
            l.words_b_to_a,
            ms(l.busy_cycles),
            l.handovers
        );
    }

    let _ = writeln!(
        out,
        "\nnodes (whole run)\n{:>4} {:>6} {:>12} {:>12} {:>12} {:>9} {:>7} {:>14}",
        "node", "role", "compute ms", "wait ms", "interrupt ms", "pixels", "reqmem", "memory words"
    );
    for (n, m) in r.totals.nodes.iter().zip(&r.memory) {
        let mem = format!(
            "{}/{} ({})",
            m.words_used,
            m.words_total,
            pct(m.words_used as f64, m.words_total as f64)
        );
        let _ = writeln!(
            out,
            "{:>4} {:>6} {:>12.3} {:>12.3} {:>12.3} {:>9} {:>7} {:>14}",
            n.node,
            n.role,
            ms(n.compute),
            ms(n.wait),
            ms(n.interrupt),
            n.pixels,
            n.reqmem,
            mem
        );
    }
    // The ray tracer's work per pixel (MTV's statistics, from the workers' annotations):
    // what a pixel cost in rays and tests, beside what it cost in cycles.
    let _ = writeln!(
        out,
        "\nray tracer per pixel (whole run)\n{:>4} {:>9} {:>7} {:>7} {:>9} {:>10} {:>11}",
        "node", "pixels", "rays", "shadow", "slab", "primitive", "compute"
    );
    for n in r.totals.nodes.iter().filter(|n| n.pixels > 0) {
        let per = |x: u64| x as f64 / n.pixels as f64;
        let _ = writeln!(
            out,
            "{:>4} {:>9} {:>7.2} {:>7.2} {:>9.1} {:>10.2} {:>11.0}",
            n.node,
            n.pixels,
            per(n.work.rays),
            per(n.work.shadow_rays),
            per(n.work.slab_tests),
            per(n.work.primitive_tests),
            per(n.compute)
        );
    }

    if i.vm == "pages" {
        // The page-granular virtual memory: requests, words and evictions per worker and
        // frame.
        let _ = writeln!(
            out,
            "\npage requests / page words received / pages evicted, per worker"
        );
        let row = |label: &str, p: &Period| {
            let cells: Vec<String> = p
                .nodes
                .iter()
                .filter(|n| n.role == "worker")
                .map(|n| format!("{}/{}/{}", n.page_requests, n.page_words, n.page_evictions))
                .collect();
            format!("{label:>6}  {}", cells.join("  "))
        };
        for f in &r.frames {
            let _ = writeln!(
                out,
                "{}",
                row(&f.frame.map_or("?".into(), |n| n.to_string()), f)
            );
        }
        let _ = writeln!(out, "{}", row("total", &r.totals));
    }

    let h = &r.host;
    let rss = h
        .peak_rss_kib
        .map_or("-".to_string(), |k| format!("{:.1} MB", k as f64 / 1024.0));
    let _ = writeln!(
        out,
        "\nprinter port: {} bytes to the board, {} to the PC, busy {:.3} s (bytes ÷ rate = {:.3} s), BUSY stalls {:.3} ms",
        r.card.bytes_to_board,
        r.card.bytes_to_pc,
        r.totals.printer_port.busy_seconds,
        r.totals.printer_port.bytes_over_rate_seconds,
        ms(r.card.stall_cycles)
    );
    let _ = writeln!(
        out,
        "run: {} of {} frames, emulated {:.3} s, wall {:.2} s, real-time factor {:.2}, peak RSS {rss}",
        r.outcome.frames_completed, i.frames, h.emulated_seconds, h.wall_seconds, h.real_time_factor
    );
    if let Some(e) = &r.outcome.error {
        let _ = writeln!(out, "error: {e}");
    }
    for e in &r.outcome.pc_errors {
        let _ = writeln!(out, "PC error: {e}");
    }
    for w in &r.outcome.pc_warnings {
        let _ = writeln!(out, "PC warning: {w}");
    }
    out
}
