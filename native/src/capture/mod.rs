//! Performance-capture reuse: a cage for a mesh that has none ([`generate_cage`]) and cage poses fitted to
//! a captured sequence of that mesh ([`fit_sequence`]), so that editing the cage edits the capture.

pub mod fit_sequence;
pub mod generate_cage;
