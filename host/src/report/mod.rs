//! The run report (issue 5, deliver 3): per frame, the emulated time and where it went —
//! node compute, node waiting, link transfer, printer-port time — the pixels each node
//! traced, the words per message type and per link, the printer-port bytes; per node the
//! memory in use; and the run's totals. As JSON ([`Report::to_json`], schema in
//! `docs/host.md`) and as a readable table ([`Report::table`]).
//!
//! The figures are aggregated while the run goes by [`ReportSink`], a trace sink whose
//! memory does not grow with the run's length. Everything in a report is a function of
//! the run's inputs, except the [`HostFigures`] (wall time, real-time factor, peak
//! memory), which measure the host.

pub mod sink;
mod table;

pub use sink::ReportSink;

use crate::pc::card::CardStats;
use crate::pc::program::PcResults;
use c40_sim::time::{seconds, Cycle, CYCLES_PER_SECOND};
use serde::Serialize;
pub use sink::TracerWork;
use sink::{end_name, PeriodAcc};

/// The report format's name and version, written into every JSON report.
pub const FORMAT: &str = "ppds-run-report";
/// The report format's version.
pub const VERSION: u32 = 1;

/// How the run was set up.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunInfo {
    /// The scene file, or `built-in thesis-20`.
    pub scene: String,
    /// The topology's name.
    pub topology: String,
    /// Nodes, root included.
    pub nodes: usize,
    /// The root's id.
    pub root: usize,
    /// The node and port of the printer-port card.
    pub card: (usize, u8),
    /// Scalar format of the firmware (`c40`, `f32`, `f64`).
    pub scalar: String,
    /// `timed` (the emulator) or `functional` (untimed: every cycle and emulated time in
    /// the report is 0).
    pub backend: String,
    /// The scheduler's quantum, cycles.
    pub quantum: Cycle,
    /// Why that quantum: `--quantum`, or the rule `run::plan_quantum` applied.
    pub quantum_reason: String,
    /// The seed.
    pub seed: u32,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// `grey` or `rgb`.
    pub pixels: String,
    /// Frames asked for.
    pub frames: u32,
    /// The self-intersection epsilon sent in START, scene units.
    pub epsilon: f64,
    /// The printer-port rate, bytes per second.
    pub printer_port_bytes_per_second: u64,
    /// H1 cycles per emulated second.
    pub cycles_per_second: u64,
    /// Comm-port cycles per word.
    pub link_word_cycles: Cycle,
    /// Motion picture coherence (START flag bit 2): frames after the first re-trace only
    /// the pixels the moved objects can change (thesis §5.2); else every frame is a full
    /// re-render.
    pub coherence: bool,
    /// The motion: `random` (the root's, thesis §4.5) or `script FILE`.
    pub motion: String,
    /// Spheres the random motion moves (`None`: all of them).
    pub moving: Option<u32>,
    /// Spheres that can move (the root's mover table: the scene's first 512 spheres).
    pub movers: u32,
    /// The illumination nets' threshold sent in START (`None`: the root's default).
    pub net_threshold: Option<f64>,
    /// The thesis's local-first search of remote spaces (START flag bit 1).
    pub local_first: bool,
    /// The workers' virtual memory: `whole` (the thesis's) or `pages`
    /// (`docs/raytrace-firmware.md`, "Virtual memory").
    pub vm: String,
    /// The page budget in words, with pages.
    pub page_words: Option<u32>,
    /// Why the run uses that virtual memory.
    pub vm_reason: String,
    /// Warnings about the scene: the reader's (`nff::Parsed::warnings`), numbers the
    /// board cannot hold (`run::scene_range_warnings`) and frame files an earlier run
    /// left in the output directory.
    pub scene_warnings: Vec<String>,
}

/// How the run ended.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Outcome {
    /// True when every node returned and the PC saw no protocol error.
    pub ok: bool,
    /// The emulator's error, if the run stopped on one.
    pub error: Option<String>,
    /// Frames the PC received in full.
    pub frames_completed: u32,
    /// Whether the PC sent STOP.
    pub stop_sent: bool,
    /// Protocol violations the PC saw.
    pub pc_errors: Vec<String>,
    /// Oddities the PC saw.
    pub pc_warnings: Vec<String>,
}

/// Messages and words of one message type.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct MessageCount {
    /// The type's name (`IMAGE`, `PACK`, …; `LITE(node)` and `SURF(node)` for the root's
    /// copies to the workers; unknown codes in hex).
    #[serde(rename = "type")]
    pub kind: String,
    /// Messages.
    pub messages: u64,
    /// Words, headers included.
    pub words: u64,
}

/// One node over a period.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct NodePeriod {
    /// The node.
    pub node: usize,
    /// `root` or `worker`.
    pub role: &'static str,
    /// Cycles running firmware outside interrupt handlers: the period's cycles while the
    /// node was alive, less `wait` and `interrupt`.
    pub compute: Cycle,
    /// Cycles waiting (IDLE, empty input FIFO, full output FIFO).
    pub wait: Cycle,
    /// Cycles in interrupt handlers.
    pub interrupt: Cycle,
    /// Pixels traced (counted by the root's frames, see [`ReportSink`]).
    pub pixels: u64,
    /// Blocks traced (by the root's frames).
    pub blocks: u64,
    /// Remote memories requested.
    pub reqmem: u64,
    /// Words of remote memory received.
    pub memory_in_words: u64,
    /// Pixels traced again after a remote memory arrived (or, with pages, after the
    /// cache was emptied).
    pub retraced: u64,
    /// Pages requested (the page-granular virtual memory).
    pub page_requests: u64,
    /// Words of pages received.
    pub page_words: u64,
    /// Pages evicted from the worker's full page cache (a victim and the pages reached
    /// only through it).
    pub page_evictions: u64,
    /// The ray tracer's work for the node's pixels (rays, shadow rays, slab and
    /// primitive tests), counted by the root's frames like `pixels`.
    pub work: TracerWork,
}

/// One link over a period.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct LinkPeriod {
    /// The link's index (the trace's).
    pub link: usize,
    /// End A (owns the token at reset) and end B.
    pub ends: [String; 2],
    /// Words A → B.
    pub words_a_to_b: u64,
    /// Words B → A.
    pub words_b_to_a: u64,
    /// Cycles moving words.
    pub busy_cycles: Cycle,
    /// Token handovers.
    pub handovers: u64,
    /// Per message type, A → B.
    pub messages_a_to_b: Vec<MessageCount>,
    /// Per message type, B → A.
    pub messages_b_to_a: Vec<MessageCount>,
}

/// The printer port over a period.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PrinterPeriod {
    /// Bytes PC → board.
    pub bytes_to_board: u64,
    /// Bytes board → PC.
    pub bytes_to_pc: u64,
    /// Both ways.
    pub bytes: u64,
    /// Cycles moving a byte.
    pub busy_cycles: Cycle,
    /// The same in seconds.
    pub busy_seconds: f64,
    /// `bytes ÷ rate`: what the thesis's footnote computes (the port's lower bound).
    pub bytes_over_rate_seconds: f64,
}

/// Where a period's time went, summed over nodes and links. These overlap: nodes work
/// while links and the printer port move words.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Split {
    /// Mean over the workers of their compute cycles.
    pub worker_compute: f64,
    /// Mean over the workers of their waiting cycles.
    pub worker_wait: f64,
    /// Mean over the workers of their interrupt cycles.
    pub worker_interrupt: f64,
    /// The root's compute cycles.
    pub root_compute: Cycle,
    /// The root's waiting cycles.
    pub root_wait: Cycle,
    /// Cycles of word transfer, summed over the comm-port links.
    pub link_transfer: Cycle,
    /// The busiest link's transfer cycles.
    pub busiest_link: Cycle,
    /// Cycles the printer port moved bytes.
    pub printer_port: Cycle,
}

/// A frame, the tail after the last frame, or the whole run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Period {
    /// The frame (from 1); `None` for the tail and the totals.
    pub frame: Option<u32>,
    /// The frame number the root's FRAMEDONE gave.
    pub root_frame: Option<u32>,
    /// First cycle (the previous frame's end; 0 for the first frame, which includes
    /// loading the scene).
    pub start: Cycle,
    /// Cycle the PC had the frame's FRAMEDONE.
    pub end: Cycle,
    /// `end − start`.
    pub cycles: Cycle,
    /// The same in emulated seconds.
    pub seconds: f64,
    /// Cycle the first word of the frame's first message reached the PC.
    pub first_message: Option<Cycle>,
    /// Cycle the frame's last message (FRAMEDONE) was complete at the PC.
    pub last_message: Option<Cycle>,
    /// Cycle the root started the frame (`note::FRAME_START`) and handed out its first
    /// blocks. The board runs ahead of the PC when the printer port is the bottleneck,
    /// so this can be before `start`.
    pub root_start: Option<Cycle>,
    /// Cycle the root sent the frame's FRAMEDONE (`note::FRAME_DONE`): every pixel of the
    /// frame had reached it.
    pub root_done: Option<Cycle>,
    /// Pixels the PC received: the pixels traced (re-traced, with coherence) in the frame.
    pub pixels_received: Option<u64>,
    /// IMAGE messages the PC received. A worker next to the root sends a block as one
    /// IMAGE (the thesis's message); one further away sends IMAGEs of sub-rectangles that
    /// fit the forwarding nodes' landing buffers (`ppds_node`), so on a grid this exceeds
    /// the blocks the workers traced (their `blocks`).
    pub blocks_received: Option<u64>,
    /// `1 − pixels_received ÷ image pixels`: the share of the image not re-traced (thesis
    /// §6.1's coherence; 0 for a full re-render, and for the first frame).
    pub coherence: Option<f64>,
    /// The frame against the full re-render of the same motion (`--check-against-full`).
    pub check: Option<FrameCheck>,
    /// Where the time went.
    pub split: Split,
    /// Per node.
    pub nodes: Vec<NodePeriod>,
    /// Per link.
    pub links: Vec<LinkPeriod>,
    /// Per message type, all links.
    pub messages: Vec<MessageCount>,
    /// The printer port.
    pub printer_port: PrinterPeriod,
}

/// A coherence frame against the full re-render of the same frame (a second run of the
/// same motion without coherence, `ppds run --check-against-full`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameCheck {
    /// The full re-render's emulated time of the frame, seconds (0 on the functional
    /// backend).
    pub full_seconds: f64,
    /// `full_seconds ÷` this frame's `seconds` (`None` without times).
    pub speedup: Option<f64>,
    /// Pixels that differ from the full re-render's frame.
    pub differing: u64,
    /// Largest difference of one value (grey level or RGB channel).
    pub max_diff: u8,
    /// PSNR against the full re-render, dB (`None` when identical).
    pub psnr_db: Option<f64>,
}

/// The animation against its full re-render, frames 2 to the last
/// (`--check-against-full`; the thesis's "reduction" of §6.2.5 and targets.md's
/// coherence-speedup).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CheckSummary {
    /// Emulated seconds of frames 2.. with coherence.
    pub coherence_seconds: f64,
    /// Emulated seconds of frames 2.. re-rendered in full.
    pub full_seconds: f64,
    /// `full_seconds ÷ coherence_seconds` (`None` without times or frames).
    pub speedup: Option<f64>,
    /// The most pixels of one frame that differ from the full re-render.
    pub max_differing: u64,
    /// The lowest PSNR of a frame, dB (`None` when every frame is identical).
    pub min_psnr_db: Option<f64>,
    /// The full re-render's report has its own per-frame figures; its totals here.
    pub full_emulated_seconds: f64,
}

/// A node's memory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NodeMemory {
    /// The node.
    pub node: usize,
    /// `root` or `worker`.
    pub role: &'static str,
    /// Words the program keeps for itself below the scene (code, vectors, buffers).
    pub reserved_words: u32,
    /// Words of scene memory in use after loading the scene (`note::MEMORY_USED`), if
    /// the firmware said.
    pub scene_words: Option<u32>,
    /// `reserved_words + scene_words`.
    pub words_used: u32,
    /// Words of local SRAM.
    pub words_total: u32,
    /// `words_used ÷ words_total`.
    pub fraction: f64,
}

/// A node's totals as the emulator counted them (a cross-check of the sink's figures).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct NodeTotals {
    /// The node.
    pub node: usize,
    /// Its clock at the end.
    pub end: Cycle,
    /// Whether its firmware returned.
    pub finished: bool,
    /// `NodeStats::compute`.
    pub compute: Cycle,
    /// `NodeStats::wait`.
    pub wait: Cycle,
    /// `NodeStats::interrupt`.
    pub interrupt: Cycle,
}

/// What the host measured: not deterministic.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HostFigures {
    /// Wall-clock seconds of the run (building the network to the end).
    pub wall_seconds: f64,
    /// Emulated seconds.
    pub emulated_seconds: f64,
    /// Emulated ÷ wall seconds.
    pub real_time_factor: f64,
    /// Peak resident memory of the process (VmHWM), KiB, where the OS says.
    pub peak_rss_kib: Option<u64>,
    /// Wall seconds at each frame's end.
    pub frame_wall_seconds: Vec<f64>,
    /// PNG files written.
    pub frames_written: Vec<String>,
    /// Trace events the report sink saw (the per-access events, `LinkAction` and
    /// `DmaBusy`, only when a trace file takes them: `TraceSink::wants_accesses`).
    pub trace_events: u64,
}

/// The whole report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// [`FORMAT`].
    pub format: &'static str,
    /// [`VERSION`].
    pub version: u32,
    /// The setup.
    pub run: RunInfo,
    /// How it ended.
    pub outcome: Outcome,
    /// One per frame the PC received.
    pub frames: Vec<Period>,
    /// After the last frame: STOP and shutdown, or a frame cut short.
    pub tail: Period,
    /// The whole run.
    pub totals: Period,
    /// The emulator's own per-node totals.
    pub node_totals: Vec<NodeTotals>,
    /// Per node.
    pub memory: Vec<NodeMemory>,
    /// The printer-port card's own count.
    pub card: CardFigures,
    /// Host measurements (not deterministic).
    pub host: HostFigures,
    /// The run against its full re-render (`--check-against-full`).
    pub check: Option<CheckSummary>,
}

/// The card's own figures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct CardFigures {
    /// Bytes PC → board.
    pub bytes_to_board: u64,
    /// Bytes board → PC.
    pub bytes_to_pc: u64,
    /// Cycles moving bytes.
    pub busy_cycles: Cycle,
    /// Cycles PC words waited for room in the card's output FIFO (BUSY high).
    pub stall_cycles: Cycle,
    /// Runs of back-to-back bytes.
    pub runs: u64,
}

impl From<CardStats> for CardFigures {
    fn from(s: CardStats) -> Self {
        CardFigures {
            bytes_to_board: s.bytes_to_board,
            bytes_to_pc: s.bytes_to_pc,
            busy_cycles: s.busy_cycles,
            stall_cycles: s.stall_cycles,
            runs: s.runs,
        }
    }
}

/// Per node, what the run handed back.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeEnd {
    /// The node's clock at the end.
    pub time: Cycle,
    /// Whether its firmware returned.
    pub finished: bool,
    /// `NodeStats::compute`.
    pub compute: Cycle,
    /// `NodeStats::wait`.
    pub wait: Cycle,
    /// `NodeStats::interrupt`.
    pub interrupt: Cycle,
}

/// What [`Report::build`] needs.
pub struct ReportInputs<'a> {
    /// The setup.
    pub info: RunInfo,
    /// The aggregated trace.
    pub sink: &'a ReportSink,
    /// Each node at the end.
    pub nodes: Vec<NodeEnd>,
    /// Words of local SRAM per node.
    pub local_words: u32,
    /// Words each program keeps below the scene: `(root, worker)`.
    pub reserved: (u32, u32),
    /// The PC's results.
    pub pc: &'a PcResults,
    /// The card's figures.
    pub card: CardStats,
    /// The emulator's error, if any.
    pub error: Option<String>,
    /// Host figures (the emulated seconds and the factor are filled in).
    pub host: HostFigures,
}

fn counts(m: impl IntoIterator<Item = (String, sink::Count)>) -> Vec<MessageCount> {
    m.into_iter()
        .map(|(kind, c)| MessageCount {
            kind,
            messages: c.messages,
            words: c.words,
        })
        .collect()
}

impl Report {
    /// Puts a report together.
    pub fn build(inp: ReportInputs<'_>) -> Report {
        let sink = inp.sink;
        let ends = sink.frame_ends();
        let card_end = inp.card.last_byte;
        let run_end = inp
            .nodes
            .iter()
            .map(|n| n.time)
            .max()
            .unwrap_or(0)
            .max(card_end);
        let root = inp.info.root;
        let n_nodes = inp.info.nodes.max(inp.nodes.len());
        let links: Vec<[String; 2]> = sink
            .header()
            .links
            .iter()
            .map(|e| [end_name(e[0]), end_name(e[1])])
            .collect();
        let node_end: Vec<Cycle> = (0..n_nodes)
            .map(|i| inp.nodes.get(i).map_or(run_end, |n| n.time))
            .collect();
        let rate = inp.info.printer_port_bytes_per_second.max(1);
        let period = |frame: Option<u32>,
                      start: Cycle,
                      end: Cycle,
                      acc: &PeriodAcc,
                      work: &PeriodAcc|
         -> Period {
            let end = end.max(start);
            let nodes: Vec<NodePeriod> = (0..n_nodes)
                .map(|i| {
                    let a = acc.nodes.get(i).cloned().unwrap_or_default();
                    let wk = work.nodes.get(i).cloned().unwrap_or_default();
                    let alive = node_end[i].min(end).saturating_sub(start);
                    NodePeriod {
                        node: i,
                        role: if i == root { "root" } else { "worker" },
                        compute: alive.saturating_sub(a.wait + a.interrupt),
                        wait: a.wait,
                        interrupt: a.interrupt,
                        pixels: wk.pixels,
                        blocks: wk.blocks,
                        reqmem: wk.reqmem,
                        memory_in_words: wk.memory_in_words,
                        retraced: wk.retraced,
                        page_requests: wk.page_requests,
                        page_evictions: wk.page_evictions,
                        work: wk.work,
                        page_words: wk.page_words,
                    }
                })
                .collect();
            let link_periods: Vec<LinkPeriod> = acc
                .links
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    let dir = |d: u8| {
                        counts(
                            l.messages
                                .iter()
                                .filter(|((e, _), _)| *e == d)
                                .map(|((_, k), c)| (crate::pc::encode::type_name(*k), *c)),
                        )
                    };
                    LinkPeriod {
                        link: i,
                        ends: links
                            .get(i)
                            .cloned()
                            .unwrap_or_else(|| ["?".into(), "?".into()]),
                        words_a_to_b: l.words[0],
                        words_b_to_a: l.words[1],
                        busy_cycles: l.busy,
                        handovers: l.handovers,
                        messages_a_to_b: dir(0),
                        messages_b_to_a: dir(1),
                    }
                })
                .collect();
            let workers: Vec<&NodePeriod> = nodes.iter().filter(|n| n.node != root).collect();
            let mean = |f: fn(&NodePeriod) -> Cycle| {
                if workers.is_empty() {
                    0.0
                } else {
                    workers.iter().map(|n| f(n) as f64).sum::<f64>() / workers.len() as f64
                }
            };
            let rootp = nodes.get(root);
            let p = acc.printer;
            let bytes = p.bytes_to_board + p.bytes_to_pc;
            Period {
                frame,
                root_frame: None,
                start,
                end,
                cycles: end - start,
                seconds: seconds(end - start),
                first_message: None,
                last_message: None,
                root_start: None,
                root_done: None,
                pixels_received: None,
                blocks_received: None,
                coherence: None,
                check: None,
                split: Split {
                    worker_compute: mean(|n| n.compute),
                    worker_wait: mean(|n| n.wait),
                    worker_interrupt: mean(|n| n.interrupt),
                    root_compute: rootp.map_or(0, |n| n.compute),
                    root_wait: rootp.map_or(0, |n| n.wait),
                    link_transfer: link_periods.iter().map(|l| l.busy_cycles).sum(),
                    busiest_link: link_periods
                        .iter()
                        .map(|l| l.busy_cycles)
                        .max()
                        .unwrap_or(0),
                    printer_port: p.busy,
                },
                nodes,
                links: link_periods,
                messages: counts(acc.messages_by_type()),
                printer_port: PrinterPeriod {
                    bytes_to_board: p.bytes_to_board,
                    bytes_to_pc: p.bytes_to_pc,
                    bytes,
                    busy_cycles: p.busy,
                    busy_seconds: seconds(p.busy),
                    bytes_over_rate_seconds: bytes as f64 / rate as f64,
                },
            }
        };
        let periods = sink.periods();
        let work = sink.work();
        let empty = PeriodAcc::default();
        let image = inp.info.width as u64 * inp.info.height as u64;
        let mut frames = Vec::new();
        let mut start = 0;
        for (k, &end) in ends.iter().enumerate() {
            let w = work.get(k).unwrap_or(&empty);
            let mut f = period(Some(k as u32 + 1), start, end, &periods[k], w);
            f.root_frame = sink.root_frames().get(k).copied();
            f.root_start = sink.root_starts().get(k).copied();
            f.root_done = sink.root_dones().get(k).copied();
            if let Some(t) = inp.pc.timings.get(k) {
                f.first_message = Some(t.first_message);
                f.last_message = Some(t.last_message);
                f.pixels_received = Some(t.pixels_received);
                f.blocks_received = Some(t.blocks);
                f.coherence = Some(coherence(t.pixels_received, image));
            }
            frames.push(f);
            start = end;
        }
        let mut tail_work = PeriodAcc::default();
        for w in work.iter().skip(ends.len()) {
            tail_work.add(w);
        }
        let last = periods.last().unwrap_or(&empty);
        let tail = period(None, start, run_end, last, &tail_work);
        let mut all = PeriodAcc::default();
        for p in periods {
            all.add(p);
        }
        let mut all_work = PeriodAcc::default();
        for w in work {
            all_work.add(w);
        }
        let mut totals = period(None, 0, run_end, &all, &all_work);
        totals.pixels_received = Some(inp.pc.timings.iter().map(|t| t.pixels_received).sum());
        totals.blocks_received = Some(inp.pc.timings.iter().map(|t| t.blocks).sum());
        totals.coherence = (!inp.pc.timings.is_empty()).then(|| {
            coherence(
                totals.pixels_received.unwrap_or(0),
                image * inp.pc.timings.len() as u64,
            )
        });
        totals.first_message = inp.pc.timings.first().map(|t| t.first_message);
        totals.last_message = inp.pc.timings.last().map(|t| t.last_message);
        let memory = (0..n_nodes)
            .map(|i| {
                let scene_words = sink.memory_used().get(i).copied().flatten();
                let reserved_words = if i == root {
                    inp.reserved.0
                } else {
                    inp.reserved.1
                };
                let words_used = reserved_words.saturating_add(scene_words.unwrap_or(0));
                NodeMemory {
                    node: i,
                    role: if i == root { "root" } else { "worker" },
                    reserved_words,
                    scene_words,
                    words_used,
                    words_total: inp.local_words,
                    fraction: words_used as f64 / inp.local_words.max(1) as f64,
                }
            })
            .collect();
        let node_totals = inp
            .nodes
            .iter()
            .enumerate()
            .map(|(i, n)| NodeTotals {
                node: i,
                end: n.time,
                finished: n.finished,
                compute: n.compute,
                wait: n.wait,
                interrupt: n.interrupt,
            })
            .collect();
        let mut host = inp.host;
        host.emulated_seconds = seconds(run_end);
        host.real_time_factor = if host.wall_seconds > 0.0 {
            host.emulated_seconds / host.wall_seconds
        } else {
            0.0
        };
        host.frame_wall_seconds = inp.pc.timings.iter().map(|t| t.wall_seconds).collect();
        host.trace_events = sink.events();
        let ok =
            inp.error.is_none() && inp.pc.errors.is_empty() && inp.nodes.iter().all(|n| n.finished);
        Report {
            format: FORMAT,
            version: VERSION,
            outcome: Outcome {
                ok,
                error: inp.error,
                frames_completed: inp.pc.timings.len() as u32,
                stop_sent: inp.pc.stop_sent,
                pc_errors: inp.pc.errors.clone(),
                pc_warnings: inp.pc.warnings.clone(),
            },
            run: inp.info,
            frames,
            tail,
            totals,
            node_totals,
            memory,
            card: inp.card.into(),
            host,
            check: None,
        }
    }

    /// The report as pretty JSON (keys in a fixed order; the same run gives the same
    /// text except in `host`).
    pub fn to_json(&self) -> String {
        // Serialising plain data with string keys cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// Adds the comparison with the full re-render of the same motion (`full`, a run of
    /// the same options without coherence): per frame its time, the speed-up and
    /// `errors[k]` (this run's frame `k` against the full run's), and the summary over
    /// frames 2.. (frame 1 is the same full render in both runs).
    pub fn add_check(&mut self, full: &Report, errors: &[crate::image::Comparison]) {
        let timed = self.run.backend == "timed";
        let n = self.frames.len().min(full.frames.len()).min(errors.len());
        for (k, c) in errors.iter().enumerate().take(n) {
            let f = full.frames[k].seconds;
            let own = self.frames[k].seconds;
            self.frames[k].check = Some(FrameCheck {
                full_seconds: f,
                speedup: (timed && own > 0.0).then(|| f / own),
                differing: c.differing as u64,
                max_diff: c.max_diff,
                psnr_db: c.psnr.is_finite().then_some(c.psnr),
            });
        }
        let coherence_seconds: f64 = self.frames[1.min(n)..n].iter().map(|p| p.seconds).sum();
        let full_seconds: f64 = full.frames[1.min(n)..n].iter().map(|p| p.seconds).sum();
        let later = &errors[1.min(n)..n];
        self.check = Some(CheckSummary {
            coherence_seconds,
            full_seconds,
            speedup: (timed && coherence_seconds > 0.0).then(|| full_seconds / coherence_seconds),
            max_differing: later.iter().map(|c| c.differing as u64).max().unwrap_or(0),
            min_psnr_db: later
                .iter()
                .map(|c| c.psnr)
                .filter(|p| p.is_finite())
                .reduce(f64::min),
            full_emulated_seconds: full.host.emulated_seconds,
        });
    }

    /// The report as a readable table.
    pub fn table(&self) -> String {
        table::render(self)
    }
}

/// `1 − traced ÷ image`: the share of an image not traced (thesis §6.1).
pub fn coherence(traced: u64, image: u64) -> f64 {
    if image == 0 {
        0.0
    } else {
        1.0 - traced as f64 / image as f64
    }
}

/// The process's peak resident memory (VmHWM) in KiB, where `/proc/self/status` says.
pub fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Cycles as milliseconds.
pub fn ms(c: Cycle) -> f64 {
    c as f64 * 1000.0 / CYCLES_PER_SECOND as f64
}
