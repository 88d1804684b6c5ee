//! The PC side of the board: the scene encoder, the printer-port interface card and the
//! PC program behind it (`docs/host.md`).
//!
//! | module | what |
//! |---|---|
//! | [`encode`] | the scene → the PC → root message stream of `docs/protocol.md` |
//! | [`card`] | the interface card: a comm-port end and a 166 KB/s printer port |
//! | [`motion`] | the animation's motion: motion scripts, and every frame's centres as the firmware holds them |
//! | [`program`] | the PC program: sends the scene, assembles frames, writes PNGs off-thread |

pub mod card;
pub mod encode;
pub mod motion;
pub mod program;
